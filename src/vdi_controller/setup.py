from setuptools import find_packages, setup

package_name = 'vdi_controller'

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
    description='Adaptive balance controllers (torque and postural throttle) and their node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller_node = vdi_controller.controller_node:main',
        ],
        # The node class, for bringup --composed (vdi_bringup.container).
        'vdi_components': [
            'controller_node = vdi_controller.controller_node:ControllerNode',
        ],
    },
)
