from setuptools import find_packages, setup

package_name = 'vdi_analysis'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    tests_require=['pytest'],
    zip_safe=True,
    maintainer='vdi maintainers',
    maintainer_email='maintainers@vdi-project.org',
    description='ROS-free analysis: closed-loop harness, sweep, identify, tune, reprocess.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'calibrate_mounting = vdi_analysis.calibrate_mounting:main',
            'identify = vdi_analysis.identify:main',
            'tune = vdi_analysis.tune:main',
            'reprocess = vdi_analysis.reprocess:main',
            'sweep = vdi_analysis.sweep:main',
        ],
    },
)
