"""compile_library's in-process memo (reducer_fmu.fmu.native.binding): the same inputs give the first
compile's bytes and mode without the compiler; a changed source, header, define or compiler compiles again."""
import hashlib
import os
import subprocess

import pytest

from reducer_fmu.fmu.native import binding

C = "#include \"a.h\"\nint evr_answer(void) { return ANSWER; }\n"


@pytest.fixture
def compiles(monkeypatch):
    """The compiler runs of the test (the memo starts empty)."""
    runs = []
    real = subprocess.run

    def run(cmd, *args, **kwargs):
        runs.append(cmd)
        return real(cmd, *args, **kwargs)

    monkeypatch.setattr(binding.subprocess, "run", run)
    monkeypatch.setattr(binding, "_COMPILED", {})
    return runs


def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest(), os.stat(path).st_mode


def test_the_same_inputs_are_compiled_once_and_give_the_same_bytes(tmp_path, compiles):
    src = tmp_path / "src"
    src.mkdir()
    (src / "a.c").write_text(C)
    (src / "a.h").write_text("#define ANSWER 42\n")
    first = binding.compile_library(tmp_path / "one" / "liba.so", ["a.c"], src)
    again = binding.compile_library(tmp_path / "two" / "other.so", ["a.c"], src)
    assert len(compiles) == 1 and _digest(again) == _digest(first)
    fresh = tmp_path / "fresh.so"  # the compiler's own output at a third path: the same bytes
    subprocess.run([str(fresh) if a == str(tmp_path / "one" / "liba.so") else a for a in compiles[0]], check=True)
    assert _digest(fresh) == _digest(first)
    del compiles[:]
    # what the compile reads changes: it runs again
    (src / "a.h").write_text("#define ANSWER 43\n")
    binding.compile_library(tmp_path / "three.so", ["a.c"], src)
    (src / "a.c").write_text(C + "/* a comment is a change */\n")
    binding.compile_library(tmp_path / "four.so", ["a.c"], src)
    binding.compile_library(tmp_path / "five.so", ["a.c"], src, defines=("EVR_X",))
    assert len(compiles) == 3
