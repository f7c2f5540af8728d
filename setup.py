"""ament_python package lgr2_ros: installs with colcon on a ROS 2 Jazzy machine and with pip here."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = "lgr2_ros"
HERE = Path(__file__).resolve().parent


def tree(folder: str) -> list[tuple[str, list[str]]]:
    """data_files entries that copy ``folder`` (recursively) under share/lgr2_ros."""
    entries: dict[str, list[str]] = {}
    for f in sorted((HERE / folder).rglob("*")):
        if f.is_file() and "__pycache__" not in f.parts:
            rel = f.relative_to(HERE)
            entries.setdefault(f"share/{PACKAGE}/{rel.parent.as_posix()}", []).append(rel.as_posix())
    return sorted(entries.items())


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["tests", "tests.*"]),
    package_data={f"{PACKAGE}.envs": ["assets/*.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        *tree("prompts"),
        *tree("policies"),
        *tree("launch"),
        *tree("config"),
        *tree(f"{PACKAGE}/envs/assets"),
    ],
    install_requires=["numpy", "gymnasium", "mujoco"],
    # `lgr2 bench sac`'s optional JAX learner; jax >= 0.5 breaks tensorflow-probability 0.25
    extras_require={
        "sbx": [
            "sbx-rl==0.28",
            "jax==0.4.38",
            "jaxlib==0.4.38",
            "flax==0.10.2",
            "optax==0.2.4",
            "chex==0.1.88",
            "tensorflow-probability==0.25",
            "dm-tree",
            "ml_dtypes",
            "opt_einsum",
            "toolz",
            "six",
        ]
    },
    python_requires=">=3.10",
    zip_safe=True,
    maintainer="lgr2_ros developers",
    maintainer_email="lgr2-ros@users.noreply.github.com",
    description="LGR2 language-guided hierarchical RL for robot arms as ROS 2 Jazzy nodes",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "lgr2 = lgr2_ros.cli:main",
            *(
                f"{n} = lgr2_ros.nodes.{n}:main"
                for n in ("sim_bridge", "perception", "language", "planner", "controller", "evaluate")
            ),
        ],
    },
)
