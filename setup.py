"""The build's one addition to pyproject.toml: the per-tick modules compiled by mypyc.

The groups of ``zswarm.protocol.compiled.GROUPS`` run every tick: a robot's force pass
(force_rate), safety filter (barrier), law (11) (control), report book (report) and loop
logic (core); the safety envelope's constants the filter calls (protocol/envelope); the
world's radio event loop (protocol/links/dcf); the world's physics step and checks on
floats (world/physics, world/checks). mypyc is mypy's
compiler: it compiles them to C from their type annotations, which mypy checks strictly
here; they give the same floats to the bit (``python -m zswarm.benches.refhash`` and
tests/test_compiled.py).

Every compiled module carries the digest of all its group's sources; if a source is edited
after the install, the group is loaded from source instead (zswarm.protocol.compiled), so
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
    """zswarm.protocol.compiled, read from its file (the package is not importable here):
    its GROUPS (the modules to compile) and group_digest."""
    import importlib.util
    path = os.path.join(HERE, "protocol", "compiled.py")
    spec = importlib.util.spec_from_file_location("_zswarm_compiled", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _source_tree(guard) -> tuple[str, list[str]]:
    """The package as it installs (zswarm/agents/... from agents/...), copied under
    build/: mypyc names a module by its folders. Each compiled module's copy ends with the
    digest of all its group's sources (zswarm.protocol.compiled). Returns the root and
    the copies to compile (paths under it)."""
    root = os.path.join(HERE, "build", "mypyc-src")
    shutil.rmtree(root, ignore_errors=True)
    pkg = os.path.join(root, "zswarm")
    os.makedirs(pkg)
    shutil.copy(os.path.join(HERE, "scripts", "__init__.py"), pkg)
    for part in PARTS:
        shutil.copytree(os.path.join(HERE, part), os.path.join(pkg, part),
                        ignore=shutil.ignore_patterns("__pycache__", "*.so"))
    sources = []
    for package, (folder, names) in guard.GROUPS.items():
        digest = guard.group_digest(package, os.path.join(HERE, folder))
        for name in names:
            copy = os.path.join("zswarm", folder, f"{name}.py")
            with open(os.path.join(root, copy), "a", encoding="utf-8") as fh:
                fh.write(f'\n\nCOMPILED_FROM_SHA256 = "{digest}"\n')
            sources.append(copy)
    return root, sources


BUILDS = {"build", "build_ext", "bdist_wheel", "editable_wheel", "develop", "install"}


def ext_modules() -> list:
    if os.environ.get("ZSWARM_PURE"):
        return []
    if not BUILDS & set(sys.argv[1:]):    # the metadata steps of a build: nothing to compile
        return []
    try:
        from mypyc.build import mypycify
    except ImportError:
        print("zswarm: mypyc not found: the per-tick maths stay pure Python", file=sys.stderr)
        return []
    guard = _guard()
    root, sources = _source_tree(guard)
    cwd = os.getcwd()
    try:
        os.chdir(root)               # module names from the folders
        # the build's own mypy settings: the hot modules' annotations are what mypyc reads
        # (mypy checks them strictly in CI); the libraries they import need not be here
        exts = mypycify(["--ignore-missing-imports", "--follow-imports=silent", *sources],
                        opt_level="3",
                        separate=True, target_dir=os.path.join(root, "c"))
    except BaseException as exc:     # mypy's errors end in SystemExit
        print(f"zswarm: mypyc could not compile the per-tick maths ({exc!r}): they stay "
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
