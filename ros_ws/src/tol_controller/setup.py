from glob import glob

from setuptools import find_packages, setup

package_name = 'tol_controller'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/robots', glob('robots/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Triangle of Life maintainers',
    maintainer_email='tol@example.org',
    description=(
        'Robot description, CPG network and steering controller for modular robots; '
        'numpy only, runs unchanged on a physical robot.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller_node = tol_controller.controller_node:main',
            'urdf = tol_controller.urdf:main',
        ],
    },
)
