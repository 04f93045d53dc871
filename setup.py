"""Build and install drivetrain_sim as an ament_python package."""

from glob import glob

from setuptools import Extension
from setuptools import find_packages
from setuptools import setup

package_name = 'drivetrain_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    # `drivetrain-sim fmu` compiles the FMU from these sources where it runs (docs/fmu.md).
    package_data={'drivetrain_sim.core': ['_kernel.c'],
                  'drivetrain_sim.files': ['_fmu2.c', '_fmu3.c', '_fmu_model.h']},
    # The compiled step kernel (docs/kernel.md). optional: without a C compiler the
    # package still installs, and the Python path runs (slower, and says so).
    ext_modules=[Extension('drivetrain_sim.core._kernel', ['drivetrain_sim/core/_kernel.c'],
                           extra_compile_args=['-O3', '-std=c99'], optional=True)],
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    # Only what a user of an apt-installed ROS 2 still needs from pip; the
    # pinned development environment is requirements.txt.
    install_requires=[
        'numpy',
        'scipy',
        'pyyaml',
        'mcap',
        'rerun-sdk',
        'matplotlib',
        'threadpoolctl',
        'rosbags',
        'distributed',
        'pyarrow',
    ],
    zip_safe=False,
    maintainer='drivetrain_sim maintainers',
    maintainer_email='maintainers@example.com',
    description='Real-time three-mass drivetrain simulation with a tuned torsional '
                'vibration absorber, as a ROS 2 node.',
    license='Apache-2.0',
    # The test dependency, as current ROS 2 packages declare it (setuptools >= 72
    # no longer knows tests_require and warns on every build).
    extras_require={
        'test': ['pytest'],
    },
    entry_points={
        'console_scripts': [
            'drivetrain-sim = drivetrain_sim.cli.main:main',
            'drivetrain_node = drivetrain_sim.ros.node:main',
            'drivetrain_lifecycle_node = drivetrain_sim.ros.node_lifecycle:main',
        ],
    },
)
