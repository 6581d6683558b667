
from setuptools import find_packages, setup

package_name = 'tol_evolution'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={'tol_evolution.run': ['presets/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Triangle of Life maintainers',
    maintainer_email='tol@example.org',
    description=(
        'Triangle of Life: CPPN genotypes, evolution with RevDEknn learning, the '
        'targeted-locomotion fitness, runs over ROS workers and their MCAP bags.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'evaluate = tol_evolution.cli.evaluate:main',
            'demo = tol_evolution.cli.demo:main',
            'describe = tol_evolution.cli.describe:main',
            'experiment = tol_evolution.cli.experiment:main',
            'evolution_node = tol_evolution.ros.evolution_node:node_main',
            'campaign = tol_evolution.cli.campaign:main',
            'main_job = tol_evolution.cli.main_job:main',
            'replay = tol_evolution.cli.replay:main',
            'export = tol_evolution.cli.export:main',
            # Moved to tol_analysis; kept so `ros2 run tol_evolution analyze` still works.
            'analyze = tol_evolution.cli.executables:analyze',
        ],
    },
)
