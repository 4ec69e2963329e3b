"""Builds the wheel that needs no system libraries (`make wheel`; slow: one
build of the core). Usage: python tools/build_wheel.py OUTDIR

From a clean copy of the tracked files, `python -m build` makes the sdist
and, from it, the wheel (pip's isolation, as `make package` has always
built them). That wheel links the system's NLopt and OpenBLAS, so
`auditwheel repair` copies them and their runtime libraries (libgfortran,
libquadmath) into `gplvm_ik.libs/` and tags the result manylinux. auditwheel
chooses the tag ("auto"): the oldest glibc whose symbol versions cover what
the core and the copied libraries use. A build on Debian 12 needs glibc 2.34
(pthread_* moved into libc.so.6 then), so it is manylinux_2_34; an older tag
needs a build on an older system (a manylinux image).

OUTDIR then holds the sdist and the repaired wheel; the wheel as built (it
needs the system libraries) goes into OUTDIR/linux/, for the package tests.
Needs auditwheel and patchelf (PyPI) in this interpreter's environment.
"""

import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import zipfile

ROOT = pathlib.Path(__file__).resolve().parents[1]
BIN = pathlib.Path(sys.executable).parent  # patchelf's binary, which auditwheel runs, is beside the interpreter
ENV = dict(os.environ, CMAKE_BUILD_PARALLEL_LEVEL="2", PATH=f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}")


def run(*cmd, cwd=None):
    r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, cwd=cwd, env=ENV)
    if r.returncode != 0:
        sys.exit(f"{' '.join(map(str, cmd))} failed:\n{(r.stdout + r.stderr)[-4000:]}")
    return r


def copy_tracked_files(dest: pathlib.Path) -> None:
    """The files a fresh clone holds, and nothing built or ignored."""
    tracked = run("git", "ls-files", "-z", cwd=ROOT).stdout.split("\0")
    for name in filter(None, tracked):
        if (ROOT / name).is_file():  # a tracked file deleted in the work tree is not in the copy
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, dest / name)


def only(paths: list, what: str) -> pathlib.Path:
    if len(paths) != 1:
        sys.exit(f"expected one {what}, found {[p.name for p in paths]}")
    return paths[0]


def describe(wheel: pathlib.Path, tag: str, largest: int = 6) -> str:
    with zipfile.ZipFile(wheel) as z:
        members = sorted(z.infolist(), key=lambda i: i.compress_size, reverse=True)
    size = wheel.stat().st_size
    unpacked = sum(i.file_size for i in members)
    lines = [f"{wheel.name}: {tag}, {size / 1e6:.1f} MB ({unpacked / 1e6:.1f} MB unpacked, {len(members)} files)",
             "largest members (compressed, unpacked, share of the wheel):"]
    lines += [f"  {i.compress_size / 1e6:6.2f} MB {i.file_size / 1e6:6.2f} MB {100 * i.compress_size / size:4.0f}%  "
              f"{i.filename}" for i in members[:largest]]
    return "\n".join(lines)


def main(out: str) -> int:
    out = pathlib.Path(out).resolve()
    for old in [*out.glob("gplvm_ik-*"), *out.glob("linux/gplvm_ik-*")]:
        old.unlink()
    (out / "linux").mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="gplvm_ik_wheel_") as tmp:
        src, built = pathlib.Path(tmp) / "src", pathlib.Path(tmp) / "dist"
        copy_tracked_files(src)
        print("building the sdist and, from it, the wheel (python -m build) ...", flush=True)
        run(sys.executable, "-m", "build", "--outdir", built, src)
        sdist = only(sorted(built.glob("gplvm_ik-*.tar.gz")), "sdist")
        wheel = only(sorted(built.glob("gplvm_ik-*.whl")), "wheel")
        print(f"repairing {wheel.name} (auditwheel repair) ...", flush=True)
        run(sys.executable, "-m", "auditwheel", "repair", "--plat", "auto", "-w", out, wheel)
        shutil.move(sdist, out / sdist.name)
        shutil.move(wheel, out / "linux" / wheel.name)
    repaired = only(sorted(out.glob("gplvm_ik-*manylinux*.whl")), "repaired wheel")
    show = json.loads(run(sys.executable, "-m", "auditwheel", "show", "--json", repaired).stdout)
    print(describe(repaired, show["overall_tag"]))
    print(f"written to {out}: {repaired.name}, {sdist.name}; the wheel as built in linux/")
    return 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1]))
