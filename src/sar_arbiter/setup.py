import os

from setuptools import setup

PACKAGE = 'sar_arbiter'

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
    description='Arbiter (paper Algorithm 3) and its ROS 2 node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'arbiter = sar_arbiter.arbiter_node:main',
        ],
    },
)
