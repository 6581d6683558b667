
from setuptools import find_packages, setup

package_name = 'tol_evolution'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={'tol_evolution': ['presets/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Triangle of Life maintainers',
    maintainer_email='tol@example.org',
    description=(
        'Triangle of Life: CPPN genotypes, evolution with RevDEknn learning, fitness, '
        'recording and analysis.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'evaluate = tol_evolution.evaluate:main',
            'demo = tol_evolution.demo:main',
            'describe = tol_evolution.descriptors:main',
            'experiment = tol_evolution.evolution_node:main',
            'evolution_node = tol_evolution.evolution_node:node_main',
            'analyze = tol_evolution.analyze:main',
            'main_job = tol_evolution.main_job:main',
        ],
    },
)
