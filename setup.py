"""
ament_python packaging of hydro_rig_sim.

Built by colcon (``colcon build``: scripts go to lib/hydro_rig_sim/ so ``ros2 run`` finds
them) or installed with pip (``make venv``: scripts go to the venv's bin/).
"""

from glob import glob

from setuptools import find_packages, setup

package_name = 'hydro_rig_sim'

INSTALL_REQUIRES = [
    'numpy>=1.26',
    'scipy>=1.11',
    'numba>=0.59',
    'PyYAML>=6.0',
    'matplotlib>=3.8',
    'rosbags>=0.11.9,<0.12',   # the bulk MCAP writer builds on rosbags' storage plugin API
    'mcap>=1.2',
    'tqdm>=4.66',
]
# Optional features; hydro_rig_sim.extras names the extra when one is missing.
EXTRAS = {
    'foxglove': ['foxglove-sdk>=0.30.3,<0.31'],
    'dask': ['dask>=2024.1', 'distributed>=2024.1'],
    'parquet': ['pyarrow>=15'],
    'test': ['pytest>=8', 'hypothesis>=6.100', 'websockets>=12'],
}
EXTRAS['all'] = sorted({req for name in ('foxglove', 'dask', 'parquet') for req in EXTRAS[name]})

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    package_data={package_name: ['scenarios/*.yaml', 'interface/*.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config',
         sorted(glob('config/*.yaml') + glob('config/*.json'))),
    ],
    # What a plain `import` of the CLI, the node and the pytest plugin needs. Lower bounds
    # only; requirements.txt pins a tested set that satisfies them. ROS 2 itself (rclpy and
    # the message packages) is not here: it comes from rosdep on a ROS install, or from the
    # ros-jazzy-* wheels (see README).
    install_requires=INSTALL_REQUIRES,
    extras_require=EXTRAS,
    zip_safe=False,
    python_requires='>=3.10',
    maintainer='hydro_rig_sim maintainers',
    maintainer_email='maintainers@hydro-rig-sim.invalid',
    description='Hydraulic cylinder test rig emulator with a ROS 2 interface',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'hydro_rig = hydro_rig_sim.cli:main',
            'hydro_rig_node = hydro_rig_sim.ros.app:main',
        ],
        # pytest plugin: the ros_context / hydro_rig / hydro_rig_process fixtures.
        'pytest11': ['hydro_rig_sim = hydro_rig_sim.testing.plugin'],
    },
)
