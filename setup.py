"""Build and install the mjopd_ros package (ament_python)."""

from glob import glob
import os

from setuptools import find_packages
from setuptools import setup

package_name = 'mjopd_ros'
version = '0.1.0'  # Keep in step with package.xml and mjopd_ros.__version__.

here = os.path.dirname(os.path.abspath(__file__))


def files(pattern):
    """Return the regular files matching a glob pattern relative to this file."""
    return sorted(
        os.path.relpath(path, here)
        for path in glob(os.path.join(here, pattern))
        if os.path.isfile(path)
    )


data_files = [
    ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
    ('share/' + package_name, ['package.xml']),
]
for folder, pattern in (('config', 'config/*.yaml'), ('launch', 'launch/*'),
                        ('layouts', 'layouts/*'), ('robots', 'robots/*.*')):
    matched = files(pattern)
    if matched:
        data_files.append((os.path.join('share', package_name, folder), matched))

console_scripts = [
    'mjopd = mjopd_ros.cli:main',
    'trajectory_publisher = mjopd_ros.nodes.trajectory_publisher:main',
    'pd_controller = mjopd_ros.nodes.pd_controller:main',
    'plant = mjopd_ros.nodes.plant:main',
    'worker = mjopd_ros.nodes.worker:main',
    'tuner = mjopd_ros.nodes.tuner:main',
    'evaluator = mjopd_ros.nodes.evaluator:main',
    'bag_replay = mjopd_ros.nodes.bag_replay:main',
]

setup(
    name=package_name,
    version=version,
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=data_files,
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='mjopd_ros developers',
    maintainer_email='dev@mjopd-ros.invalid',
    description='Minimum-jerk trajectories, PD control and GA tuning of a 2-DOF arm on ROS 2',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': console_scripts,
    },
)
