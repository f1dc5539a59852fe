"""numba caches a function until its own file changes; dem_core's guard also
recompiles it when a kernel it inlines from another file changed."""
import subprocess
import sys
import textwrap

KERNEL = "import numba as nb\n\n@nb.njit(inline='always')\ndef kernel(x):\n    return x + {}\n"
CALLER = textwrap.dedent("""
    import numba as nb
    from .kernel import kernel

    @nb.njit(cache=True)
    def caller(x):
        return kernel(x)
    """)
RUN = textwrap.dedent("""
    import sys
    sys.path.insert(0, sys.argv[1])
    import pkg.caller
    from dem_core._numba_cache import drop_stale_caches
    drop_stale_caches("pkg")
    print(pkg.caller.caller(0.0))
    """)


def _run(tmp_path):
    out = subprocess.run([sys.executable, "-c", RUN, str(tmp_path)], capture_output=True,
                         text=True, check=True)
    return float(out.stdout.split()[-1])


def test_edited_inlined_kernel_is_recompiled(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "caller.py").write_text(CALLER)
    (pkg / "kernel.py").write_text(KERNEL.format(1.0))
    assert _run(tmp_path) == 1.0
    (pkg / "kernel.py").write_text(KERNEL.format(2.0))
    assert _run(tmp_path) == 2.0
    assert _run(tmp_path) == 2.0          # and cached again
