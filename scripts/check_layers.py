#!/usr/bin/python3
"""The layer rule: a source file includes only headers of its own layer or of layers below it.

    scripts/check_layers.py [ROOT]

Reads every #include "..." of the folders below (ROOT defaults to the repository) and exits 1, naming
each offending line, when a file includes a header of a higher layer, or a header that is in no layer.
docs/architecture.md lists the same layers between its 'layers' markers, with the library each folder is
built into; the layers must agree with this list and the libraries with src/CMakeLists.txt, and its
'public-headers' list must name every header of include/flow4d, so none of them can change alone.
Tests, benchmarks and examples may include anything and are not read.
"""
import pathlib
import re
import sys

# Bottom first: (layer, folder). A folder belongs to one layer; the public headers are the bottom so that
# every layer may use the API's vocabulary (flow4d/error.h, flow4d/device.h) while they include nothing
# of the implementation.
LAYERS = [
    ("public", "include/flow4d"),
    ("core", "src/core"),
    ("host_ref", "host_ref"),
    ("io", "src/io"),
    ("vk", "src/vk"),
    ("ops", "src/ops"),
    ("sparse", "src/sparse"),
    ("model", "src/model"),
    ("cpu", "src/cpu"),
    ("backend", "src/backend"),
    ("api", "src/api"),
    ("formats", "src/formats"),
    ("eval", "src/eval"),
    ("synth", "src/synth"),
    ("train", "src/train"),
    ("check", "src/check"),
    ("tools", "src/tools"),
    ("cli", "src/cli"),
    ("python", "python"),
]
# The command and the Python module are thin shells over the public API: they include public headers and
# their own, nothing of the implementation (CMake links them to the public libraries only).
PUBLIC_ONLY = {"src/cli", "python"}
SOURCE_SUFFIXES = {".h", ".cpp", ".in"}
INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"', re.MULTILINE)


def header_folder(root: pathlib.Path, including: pathlib.Path, name: str):
    """The layer folder of an included header, or None for one that is in none of them."""
    candidates = [including.parent / name, root / "include" / name, root / "src" / name, root / name]
    for path in candidates:
        if path.is_file():
            rel = path.resolve().relative_to(root.resolve()).as_posix()
            for _, folder in LAYERS:
                if rel.startswith(folder + "/"):
                    return folder
            return None
    # Generated headers (flow4d/version.h, the shaders' registry) live in the build tree.
    if name.startswith("flow4d/"):
        return "include/flow4d"
    return "generated"


def marked_block(text: str, name: str) -> str:
    block = re.search(rf"<!-- {name} -->(.*?)<!-- /{name} -->", text, re.DOTALL)
    return block.group(1) if block else ""


def documented_layers(doc: str):
    """(layer, folder) and folder -> library, from the table's rows: | rank | `layer` | `folder` | library |"""
    rows = re.findall(r"^\|\s*\d+\s*\|\s*`([\w-]+)`\s*\|\s*`([^`]+)`\s*\|\s*([^|]+?)\s*\|",
                      marked_block(doc, "layers"), re.MULTILINE)
    return [(name, folder) for name, folder, _ in rows], {folder: library for _, folder, library in rows}


def docs_problems(root: pathlib.Path):
    doc = (root / "docs" / "architecture.md").read_text()
    layers, libraries = documented_layers(doc)
    problems = []
    if layers != LAYERS:
        problems.append(f"docs/architecture.md: its layers table is {layers}, scripts/check_layers.py's is {LAYERS}")
    cmake = (root / "src" / "CMakeLists.txt").read_text()
    for variable, library in (("FLOW4D_ENGINE_FOLDERS", "libflow4d"), ("FLOW4D_TOOLS_FOLDERS", "libflow4d_tools")):
        listed = re.search(rf"set\({variable} ([^)]*)\)", cmake)
        built = {"src/" + f for f in listed.group(1).split()} if listed else set()
        documented = {folder for folder, lib in libraries.items() if lib == library and folder.startswith("src/")}
        if built != documented:
            problems.append(f"docs/architecture.md puts {sorted(documented)} in {library}; "
                            f"src/CMakeLists.txt ({variable}) builds {sorted(built)} into it")
    headers = {p.name.removesuffix(".in") for p in (root / "include" / "flow4d").iterdir() if p.suffix in (".h", ".in")}
    named = set(re.findall(r"`([\w]+\.h)`", marked_block(doc, "public-headers")))
    if headers != named:
        problems.append(f"docs/architecture.md's public-headers list names {sorted(named)}; "
                        f"include/flow4d has {sorted(headers)}")
    return problems


def main() -> int:
    root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else pathlib.Path(__file__).resolve().parent.parent)
    rank = {folder: i for i, (_, folder) in enumerate(LAYERS)}
    problems = docs_problems(root)
    files = 0
    for _, folder in LAYERS:
        for path in sorted((root / folder).rglob("*")):
            if path.suffix not in SOURCE_SUFFIXES or not path.is_file():
                continue
            files += 1
            text = path.read_text(errors="replace")
            for match in INCLUDE.finditer(text):
                target = header_folder(root, path, match.group(1))
                line = text.count("\n", 0, match.start()) + 1
                where = f"{path.relative_to(root)}:{line}: #include \"{match.group(1)}\""
                if target == "generated":
                    continue
                if target is None:
                    problems.append(f"{where} names a header in no layer")
                elif rank[target] > rank[folder]:
                    problems.append(f"{where} reaches up from {folder} to {target}")
                elif folder in PUBLIC_ONLY and target not in (folder, "include/flow4d"):
                    problems.append(f"{where}: {folder} uses the public API only, not {target}")
    for p in problems:
        print(p, file=sys.stderr)
    if problems:
        print(f"check_layers: {len(problems)} include(s) break the layer rule", file=sys.stderr)
        return 1
    print(f"check_layers: {files} files in {len(LAYERS)} layers, every include stays in its layer or points down; docs/architecture.md agrees")
    return 0


if __name__ == "__main__":
    sys.exit(main())
