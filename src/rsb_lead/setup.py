"""ament_python package rsb_lead: Lead robot: laser localization, global planner, 0.2 Hz waypoint broadcast, heartbeat, monitoring."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'rsb_lead'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},     # colcon test runs pytest on test/ when this names it
    zip_safe=True,
    maintainer='RSB team',
    maintainer_email='rsb@example.invalid',
    description='Lead robot: laser localization, global planner, 0.2 Hz waypoint broadcast, heartbeat, monitoring.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'lead_node = rsb_lead.lead_node:main',
        ],
    },
)
