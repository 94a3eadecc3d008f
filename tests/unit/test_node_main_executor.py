"""SAR_UAV_EXECUTOR picks every node's executor; anything else is refused naming the variable."""

from __future__ import annotations

import pytest
from rclpy.executors import SingleThreadedExecutor
from sar_core.errors import ConfigError
from sar_ros.node_main import EXECUTOR_ENV, executor_factory_from_environment


def test_the_default_executor_is_single_threaded(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(EXECUTOR_ENV, raising=False)
    assert executor_factory_from_environment() is SingleThreadedExecutor
    monkeypatch.setenv(EXECUTOR_ENV, "")
    assert executor_factory_from_environment() is SingleThreadedExecutor


def test_events_picks_the_events_executor(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(EXECUTOR_ENV, "events")
    assert executor_factory_from_environment().__name__ == "EventsExecutor"


def test_an_unknown_executor_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(EXECUTOR_ENV, "multi")
    with pytest.raises(ConfigError, match="SAR_UAV_EXECUTOR: got 'multi'; accepted: single or events"):
        executor_factory_from_environment()
