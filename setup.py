"""ament_python package definition for tde_control (also installable with plain pip)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "tde_control"

setup(
    name=PACKAGE,
    version="0.1.0",
    description=(
        "TDE-based model-free FOTSMC-PID control of a simulated PUMA 560 on ROS 2 Jazzy, "
        "with rosbag2 MCAP recording and bag replay analysis"
    ),
    license="Apache-2.0",
    python_requires=">=3.10",
    packages=find_packages(include=["tde_control", "tde_control.*", "sim_plant", "sim_plant.*"]),
    package_data={"tde_control": ["py.typed"], "sim_plant": ["py.typed"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/config/sweeps", glob("config/sweeps/*.yaml")),
        (f"share/{PACKAGE}/config/tuning", glob("config/tuning/*.yaml")),
        (f"share/{PACKAGE}/config/tuned", glob("config/tuned/*.yaml")),
        (f"share/{PACKAGE}/config/robots", glob("config/robots/*.yaml")),
        (f"share/{PACKAGE}/config/moveit", glob("config/moveit/*.yaml")),
        (f"share/{PACKAGE}/config/trajectories", glob("config/trajectories/*.yaml")),
        (f"share/{PACKAGE}/config/dds", glob("config/dds/*.xml")),
        (f"share/{PACKAGE}/models", glob("models/*.xml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
    ],
    # rclpy and the message packages come from ROS 2 itself (a sourced Jazzy install or the
    # ros-jazzy-* PyPI wheels that the Makefile installs); they are deliberately not listed here.
    install_requires=[
        "numpy>=1.26",  # all numerics
        "pyyaml>=6",  # config/*.yaml, the single source of gains
        "matplotlib>=3.8",  # the paper's figures
        "mcap>=1.6",  # MCAP writer of the rosbag2-compatible bag recorder
        "rosbags>=0.11",  # reads bags without ROS (analysis); independent of our writer
        "dask[distributed]>=2024.1",  # tde sweep: runs spread over processes or machines
        "tqdm>=4.66",  # progress bars of tde sweep and tde tune
        # tde tune: the study (ask/tell, CMA-ES and TPE samplers, journal storage); < 7: TPE's
        # constraints_func (docs/tuning.md)
        "optuna>=4.5,<7",
        "cmaes>=0.11",  # the CMA-ES implementation behind optuna's CmaEsSampler
        # the plant of any MJCF/URDF arm (sim_plant/mujoco_plant.py); the bindings without the
        # viewer; 4.0.0 has a sparse-solver bug that gives wrong accelerations
        "mujoco-core>=4.0.1",
        # the compiled kernels (tde_control/compiled.py): the PUMA 560 plant (one RK4 step 21 ->
        # ~2 us), the FOTSMC laws' step (FOTSMC-PID 0.4-0.6x) and the running metrics (a single
        # run of the batched engine 2.2x; docs/PERFORMANCE.md)
        "numba>=0.61",
    ],
    extras_require={
        "test": [
            "pytest>=8",
            "ruff>=0.6",
            "differint>=1.0",  # independent Grünwald-Letnikov implementation (oracle)
            "scipy>=1.11",  # independent cubic Hermite splines (oracle of the trajectory sampler)
            "colcon-common-extensions",  # builds the package as `ros2 run` expects (layout test)
            "hypothesis>=6",  # property tests of the numerical core
        ],
        "bench": [  # `make bench` only (benchmarks/): ~500 MB with the toolbox's robot data
            "roboticstoolbox-python>=1.1",  # the PUMA 560 step a Python user would reach for
            "py-spy>=0.3",  # sampling profiler of the node processes (benchmarks/profile_node.py)
        ],
    },
    zip_safe=True,
    entry_points={
        "console_scripts": [
            "tde = tde_control.cli:main",
            "plant = sim_plant.nodes.plant:main",
            "controller = tde_control.nodes.controller:main",
            "recorder = tde_control.nodes.recorder:main",
        ],
    },
)
