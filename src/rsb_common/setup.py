"""ament_python package rsb_common: Shared, ROS-free building blocks of the barrel system: scenario files, topic table and QoS, message integrity."""
from setuptools import find_packages, setup

package_name = 'rsb_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    extras_require={'test': ['pytest']},     # colcon test runs pytest on test/ when this names it
    zip_safe=True,
    maintainer='RSB team',
    maintainer_email='rsb@example.invalid',
    description='Shared, ROS-free building blocks of the barrel system: scenario files, topic table and QoS, message integrity.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)
