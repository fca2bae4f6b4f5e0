from setuptools import find_packages, setup

package_name = 'vdi_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/models', ['models/vdi_pendulum.xml']),
    ],
    install_requires=['setuptools'],
    tests_require=['pytest'],
    zip_safe=True,
    maintainer='vdi maintainers',
    maintainer_email='maintainers@vdi-project.org',
    description='Inverted pendulum on an accelerating base with the VDI sensors, ground truth.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sim_node = vdi_sim.sim_node:main',
        ],
        # The node class, for bringup --composed (vdi_bringup.container).
        'vdi_components': [
            'sim_node = vdi_sim.sim_node:SimNode',
        ],
    },
)
