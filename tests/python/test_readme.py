"""The README's Python quick start runs as written."""

import pathlib
import re
import warnings

README = pathlib.Path(__file__).resolve().parents[2] / "README.md"


def test_readme_python_quick_start_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "the README has a Python quick start"
    for code in blocks:
        # Gymnasium warns of an id "out of date" when a higher version of its name exists: the
        # README's ids are the newest, and nothing else warns either.
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            exec(compile(code, str(README), "exec"), {"__name__": "__readme__"})


def test_readme_installs_the_render_extra_that_brings_pillow():
    text = README.read_text()
    assert 'pip install "./bindings/python[render]"' in text, "the README names the render extra"
    pyproject = (README.parent / "bindings/python/pyproject.toml").read_text()
    assert re.search(r'^render = \["pillow>=', pyproject, flags=re.M), "the render extra brings Pillow"
