import os

from setuptools import setup

PACKAGE = 'sar_search'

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
    description='Search missions: area division, search patterns, coverage from flown tracks.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'search_planner = sar_search.search_planner_node:main',
        ],
    },
)
