"""Scene files for the tests that edit a shipped example as text (the way a user edits a
TOML) and write it into a temporary folder."""

import os

EXAMPLES = os.path.join(os.path.dirname(__file__), "..", "examples")


def example_variant(name, replace):
    """The text of ``examples/NAME`` with each key of ``replace`` replaced by its value;
    a key that is not in the file fails the test (the example changed under it)."""
    with open(os.path.join(EXAMPLES, name), encoding="utf-8") as f:
        text = f.read()
    for a, b in replace.items():
        assert a in text, f"{name} no longer contains {a!r}"
        text = text.replace(a, b)
    return text


def write_scene(folder, text, name="s.toml"):
    """Write ``text`` (str or bytes) to ``folder/name``; returns the path as str."""
    path = folder / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return str(path)
