from setuptools import find_packages, setup

package_name = 'tol_tracking'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Triangle of Life maintainers',
    maintainer_email='tol@example.org',
    description=(
        "Pose of a robot's core from an overhead camera: an ArUco marker on the core, one on "
        'the floor as the world frame.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'aruco_pose_node = tol_tracking.aruco_pose_node:main',
            'aruco_marker = tol_tracking.marker_image:main',
        ],
    },
)
