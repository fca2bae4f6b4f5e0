from glob import glob

from setuptools import find_packages, setup

package_name = 'vdi_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # The workspace's parameter and system files, so that an installed bringup finds them.
        ('share/' + package_name + '/config', glob('../../config/*.yaml')),
    ],
    install_requires=['setuptools'],
    tests_require=['pytest'],
    zip_safe=True,
    maintainer='vdi maintainers',
    maintainer_email='maintainers@vdi-project.org',
    description='Bring-up from YAML, bag recording, topic echo, figures and the demo of vdi.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'bringup = vdi_bringup.bringup:main',
            'container = vdi_bringup.container:main',
            'record = vdi_bringup.record:main',
            'play = vdi_bringup.play:main',
            'echo = vdi_bringup.echo:main',
            'plot = vdi_bringup.plot:main',
            'demo = vdi_bringup.demo:main',
        ],
    },
)
