import os

from setuptools import setup

PACKAGE = 'sar_sim'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=[PACKAGE],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        (os.path.join('share', PACKAGE), ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='SAR UAV planner maintainers',
    maintainer_email='maintainers@sar-uav.org',
    description='Simulated UAV and base station, and the MAVLink bridge.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'uav_sim = sar_sim.uav_sim_node:main',
            'mavlink_bridge = sar_sim.mavlink_bridge_node:main',
            'autopilot_emulator = sar_sim.autopilot_emulator:main',
        ],
    },
)
