"""ament_python package rsb_sim: Simulator of the barrel robots: wheel and motor dynamics, simulated SICK LMS200 laser scan, ground truth, fault injection."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'rsb_sim'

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
    description='Simulator of the barrel robots: wheel and motor dynamics, simulated SICK LMS200 laser scan, ground truth, fault injection.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sim_node = rsb_sim.sim_node:main',
        ],
    },
)
