"""The build's one addition to pyproject.toml: a robot's per-tick modules compiled by mypyc.

The modules of ``zswarm.agents._compiled.HOT`` run for every robot every tick: the force
pass (force_rate), the safety filter (barrier), law (11) (control), the report book
(report) and the loop logic (core). mypyc is mypy's compiler: it compiles them to C from
their type annotations, which mypy checks strictly here; they give the same floats to the
bit (``python -m zswarm.benches.refhash`` and tests/test_compiled.py).

Every compiled module carries the digest of all their sources; if a source is edited
after the install, they are all loaded from source instead (zswarm.agents._compiled), so
an editable install never runs stale code. ``ZSWARM_PURE=1`` at install, a failed compile
or a missing C compiler leave the pure Python: the same numbers, only slower.
"""
from __future__ import annotations

import os
import shutil
import sys

from setuptools import setup

HERE = os.path.dirname(os.path.abspath(__file__))
PARTS = ("agents", "world", "protocol")                  # zswarm.<part> is the folder <part>/


def _guard():
    """zswarm.agents._compiled, read from its file (the package is not importable here):
    its HOT (the modules to compile) and sources_digest."""
    import importlib.util
    path = os.path.join(HERE, "agents", "_compiled.py")
    spec = importlib.util.spec_from_file_location("_zswarm_compiled", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _source_tree(guard) -> str:
    """The package as it installs (zswarm/agents/... from agents/...), copied under
    build/: mypyc names a module by its folders. Each hot module's copy ends with the
    digest of all their sources (zswarm.agents._compiled)."""
    root = os.path.join(HERE, "build", "mypyc-src")
    shutil.rmtree(root, ignore_errors=True)
    pkg = os.path.join(root, "zswarm")
    os.makedirs(pkg)
    shutil.copy(os.path.join(HERE, "scripts", "__init__.py"), pkg)
    for part in PARTS:
        shutil.copytree(os.path.join(HERE, part), os.path.join(pkg, part),
                        ignore=shutil.ignore_patterns("__pycache__", "*.so"))
    digest = guard.sources_digest(os.path.join(HERE, "agents"))
    for name in guard.HOT:
        with open(os.path.join(pkg, "agents", f"{name}.py"), "a", encoding="utf-8") as fh:
            fh.write(f'\n\nCOMPILED_FROM_SHA256 = "{digest}"\n')
    return root


BUILDS = {"build", "build_ext", "bdist_wheel", "editable_wheel", "develop", "install"}


def ext_modules() -> list:
    if os.environ.get("ZSWARM_PURE"):
        return []
    if not BUILDS & set(sys.argv[1:]):    # the metadata steps of a build: nothing to compile
        return []
    try:
        from mypyc.build import mypycify
    except ImportError:
        print("zswarm: mypyc not found: the robot's maths stay pure Python", file=sys.stderr)
        return []
    guard = _guard()
    root = _source_tree(guard)
    cwd = os.getcwd()
    try:
        os.chdir(root)               # module names from the folders
        # the build's own mypy settings: the hot modules' annotations are what mypyc reads
        # (mypy checks them strictly in CI); the libraries they import need not be here
        exts = mypycify(["--ignore-missing-imports", "--follow-imports=silent",
                         *(os.path.join("zswarm", "agents", f"{name}.py") for name in guard.HOT)],
                        opt_level="3",
                        separate=True, target_dir=os.path.join(root, "c"))
    except BaseException as exc:     # mypy's errors end in SystemExit
        print(f"zswarm: mypyc could not compile the robot's maths ({exc!r}): they stay "
              "pure Python", file=sys.stderr)
        return []
    finally:
        os.chdir(cwd)
    for ext in exts:
        ext.optional = True          # no C compiler: a warning and the pure Python
        ext.depends = []             # mypyc's headers are rebuilt with the sources each time
        ext.sources = [s if os.path.isabs(s) else os.path.join(root, s) for s in ext.sources]
        ext.include_dirs = [d if os.path.isabs(d) else os.path.join(root, d)
                            for d in ext.include_dirs]
    return exts


setup(ext_modules=ext_modules())
