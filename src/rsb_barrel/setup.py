"""ament_python package rsb_barrel: Local controller of one barrel robot: command checking, trajectory, dead reckoning, wheel PID, heartbeat watchdog."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'rsb_barrel'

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
    description='Local controller of one barrel robot: command checking, trajectory, dead reckoning, wheel PID, heartbeat watchdog.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'barrel_node = rsb_barrel.barrel_node:main',
            'barrel_fleet = rsb_barrel.barrel_fleet:main',
        ],
    },
)
