"""ament_python package rsb_experiments: in-process experiments combining the simulator, the barrel controller and the lead (thesis chapter 6)."""
from glob import glob

from setuptools import find_packages, setup

package_name = 'rsb_experiments'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='RSB team',
    maintainer_email='rsb@example.invalid',
    description='In-process experiments combining the simulator, the barrel controller and the lead (thesis chapter 6).',
    license='Apache-2.0',
)
