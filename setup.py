from glob import glob

from setuptools import find_packages, setup

package_name = 'crane_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/config/loads', glob('config/loads/*.yaml')),
        ('share/' + package_name + '/config/rviz', glob('config/rviz/*.rviz')),
        ('share/' + package_name + '/config/foxglove', glob('config/foxglove/*.json')),
        ('share/' + package_name + '/config/scenarios', glob('config/scenarios/*.yaml')),
        ('share/' + package_name + '/config/studies', glob('config/studies/*.yaml')),
        ('share/' + package_name + '/config/trajectories', glob('config/trajectories/*.yaml')),
        ('share/' + package_name + '/config/cosim', glob('config/cosim/*')),
        ('share/' + package_name + '/launch', glob('launch/*.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='crane_sim developers',
    maintainer_email='crane-sim@example.com',
    description='Simulator of the load carried by a mobile (truck) crane.',
    license='Apache-2.0',
    extras_require={'test': ['pytest'], 'envs': ['gymnasium>=1.1,<2', 'moviepy>=1.0.3,<3']},
    entry_points={
        'console_scripts': [
            'dynamics = crane_sim.nodes.dynamics:main',
            'control_profiles = crane_sim.nodes.control_profiles:main',
            'antisway_controller = crane_sim.nodes.antisway_controller:main',
            'recorder = crane_sim.nodes.recorder:main',
            'replay = crane_sim.nodes.replay:main',
            'trajectory_controller = crane_sim.nodes.trajectory_controller:main',
            'crane-sim = crane_sim.cli:main',
        ],
    },
)
