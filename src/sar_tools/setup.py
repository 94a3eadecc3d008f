import os
from glob import glob

from setuptools import setup

PACKAGE = 'sar_tools'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=[PACKAGE],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        (os.path.join('share', PACKAGE), ['package.xml']),
        (os.path.join('share', PACKAGE, 'launch'), glob('launch/*.launch.py')),
        # The scenario files live at the repository root (config/) so that users
        # find them at once; they are installed here for `ros2 launch` and sar-uav.
        (os.path.join('share', PACKAGE, 'config'), glob('../../config/*.yaml')),
        # Networks of the scenarios (radio.sites_file, relative to the scenario file).
        (os.path.join('share', PACKAGE, 'config', 'sites'), glob('../../config/sites/*.csv')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='SAR UAV planner maintainers',
    maintainer_email='maintainers@sar-uav.org',
    description='The sar-uav command, scenario files and launch files.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sar-uav = sar_tools.cli:main',
            'recorder = sar_tools.recorder_node:main',
            'uav_stack = sar_tools.uav_stack:main',
        ],
    },
)
