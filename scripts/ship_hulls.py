"""Writes the built-in objects' CoACD decompositions into ``mjcf/shipped/hulls`` (run after a
change to a built-in's mesh, to ``DecompositionParams``' defaults or to the CoACD version): each
object decomposed afresh in an empty cache, the files there copied over the shipped ones."""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from mjcf import decompose, library


def main() -> None:
    shipped = decompose.SHIPPED
    with tempfile.TemporaryDirectory() as cache:
        os.environ["GRASPEVAL_CACHE"] = cache
        decompose.SHIPPED = Path(cache) / "none"  # decomposed afresh, not read back
        for name in library.BUILTINS:
            asset = library.resolve(name)
            print(f"{name}: {len(asset.hulls)} hulls")
        shutil.rmtree(shipped, ignore_errors=True)
        shutil.copytree(Path(cache) / "hulls", shipped)
    print(f"wrote {len(list(shipped.glob('*.npz')))} files to {shipped}")


if __name__ == "__main__":
    main()
