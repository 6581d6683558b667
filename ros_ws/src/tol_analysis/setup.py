from setuptools import find_packages, setup

package_name = 'tol_analysis'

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
        'Triangle of Life analysis: reads run bags and redraws the paper\'s figures and '
        'statistics.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'analyze = tol_analysis.analyze:main',
        ],
    },
)
