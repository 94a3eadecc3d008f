"""The ROS domain of the ground side in tests of ground_link (``sar-uav mission --ground-domain``)."""

from __future__ import annotations

import os

MAX_DOMAIN_ID = 232


def ground_domain_id() -> int:
    """``SAR_UAV_GROUND_DOMAIN_ID``, else the run's own domain + 100 (test runs claim 10-99, so it is
    no other run's UAV domain), else + 1 when that would pass 232."""
    if "SAR_UAV_GROUND_DOMAIN_ID" in os.environ:
        return int(os.environ["SAR_UAV_GROUND_DOMAIN_ID"])
    uav = int(os.environ["ROS_DOMAIN_ID"])
    return uav + 100 if uav + 100 <= MAX_DOMAIN_ID else uav + 1
