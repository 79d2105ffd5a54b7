"""Independent CDR check with `rosbags` (PyPI): decode what Rust wrote, encode for Rust to decode.

Usage: rosbags_cdr.py DIR PACKAGE_DIR

DIR holds, per type, `<name>.json` (the example value, as serde_json wrote it), `<name>.type`
(the ROS type name) and `<name>.rust.cdr` (the payload our Rust code produced). For each, this
script registers the types from the package's .msg/.srv text, decodes the Rust payload and
compares it field by field with the JSON, then builds the same value itself and writes
`<name>.py.cdr`. It prints one line per type and exits 1 on the first mismatch.
"""

import json
import pathlib
import sys

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

DTYPES = {"float64": np.float64, "float32": np.float32, "uint8": np.uint8, "uint32": np.uint32,
          "uint64": np.uint64, "int32": np.int32, "uint16": np.uint16, "int16": np.int16}


def register(store, package_dir):
    types = {}
    for path in sorted((package_dir / "msg").glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"corti_msgs/msg/{path.stem}"))
    for path in sorted((package_dir / "srv").glob("*.srv")):
        request, response = path.read_text().split("\n---\n")
        # A service half names sibling messages by package-relative names; spell them out.
        request = request.replace("StimulusSpec ", "corti_msgs/msg/StimulusSpec ")
        for half, text in (("Request", request), ("Response", response)):
            # rosbags files every type under <package>/msg/; services live under srv/.
            for key, value in get_types_from_msg(text, f"corti_msgs/srv/{path.stem}_{half}").items():
                types[key.replace("/srv/msg/", "/srv/")] = value
    store.register(types)


def field_types(store, typename):
    """(name, kind, detail) per field, from the registered definition."""
    _, fields = store.fielddefs[typename][0], store.fielddefs[typename][1]
    return fields


def build(store, typename, value):
    cls = store.types[typename]
    kwargs = {}
    for name, desc in store.fielddefs[typename][1]:
        kwargs[name] = build_field(store, desc, value[name])
    return cls(**kwargs)


def build_field(store, desc, v):
    kind = desc[0]
    if kind == 1:  # base type
        base = desc[1][0]
        if base == "string":
            return v
        if base == "bool":
            return bool(v)
        return DTYPES[base](v).item() if base in DTYPES else v
    if kind == 2:  # named (nested) type
        return build(store, desc[1], v)
    if kind in (3, 4):  # array or sequence
        inner = desc[1][0]
        if inner[0] == 1 and inner[1][0] in DTYPES:
            return np.array(v, dtype=DTYPES[inner[1][0]])
        return [build_field(store, inner, x) for x in v]
    raise ValueError(f"unknown field kind {desc}")


def compare(store, typename, decoded, value, path):
    for name, desc in store.fielddefs[typename][1]:
        compare_field(store, desc, getattr(decoded, name), value[name], f"{path}.{name}")


def compare_field(store, desc, got, want, path):
    kind = desc[0]
    if kind == 1:
        base = desc[1][0]
        if base == "float32":
            ok = np.float32(got) == np.float32(want)
        else:
            ok = got == want
        if not ok:
            raise AssertionError(f"{path}: rosbags decoded {got!r}, Rust sent {want!r}")
    elif kind == 2:
        compare(store, desc[1], got, want, path)
    else:
        inner = desc[1][0]
        if len(got) != len(want):
            raise AssertionError(f"{path}: length {len(got)} against {len(want)}")
        for i, (g, w) in enumerate(zip(got, want)):
            compare_field(store, inner, g, w, f"{path}[{i}]")


def main():
    directory, package_dir = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    store = get_typestore(Stores.ROS2_JAZZY)
    register(store, package_dir)
    for meta in sorted(directory.glob("*.type")):
        name = meta.stem
        typename = meta.read_text().strip()
        value = json.loads((directory / f"{name}.json").read_text())
        raw = (directory / f"{name}.rust.cdr").read_bytes()
        decoded = store.deserialize_cdr(raw, typename)
        compare(store, typename, decoded, value, name)
        ours = store.serialize_cdr(build(store, typename, value), typename)
        (directory / f"{name}.py.cdr").write_bytes(bytes(ours))
        same = "identical bytes" if bytes(ours) == raw else "different bytes"
        print(f"{typename}: decoded {len(raw)} bytes, encoded {len(ours)} ({same})")


if __name__ == "__main__":
    main()
