import os

from setuptools import setup

PACKAGE = 'sar_network'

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
    description='The ground_link node: the operator link between the UAV and the ground station.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'ground_link = sar_network.ground_link_node:main',
        ],
    },
)
