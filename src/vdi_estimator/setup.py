from setuptools import find_packages, setup

package_name = 'vdi_estimator'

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
    description='Inclination to the dynamic equilibrium axis from two IMUs and a gyro.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'estimator_node = vdi_estimator.estimator_node:main',
        ],
        # The node class, for bringup --composed (vdi_bringup.container).
        'vdi_components': [
            'estimator_node = vdi_estimator.estimator_node:EstimatorNode',
        ],
    },
)
