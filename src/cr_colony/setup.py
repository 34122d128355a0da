from setuptools import find_packages, setup

package_name = 'cr_colony'

setup(
    name=package_name,
    version='0.2.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Cyber Rodent ROS 2 developers',
    maintainer_email='cyber-rodent@users.noreply.github.com',
    description=open('package.xml').read().split('<description>')[1].split('</description>')[0],
    license='Apache-2.0',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [
            'colony_sim = cr_colony.world_node:main',
            'colony_agent = cr_colony.agent_node:main',
            'colony_ir_link = cr_colony.ir_link_node:main',
        ],
    },
)
