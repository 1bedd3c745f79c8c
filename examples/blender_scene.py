"""Write the example still life as a .blend (Blender primitives only; nothing binary ships).

    python examples/blender_scene.py still_life.blend

Open it in Blender, or name it in a config: ``[system] name = "blender"``, ``blend =
"still_life.blend"`` with a ``[[system.parameters]]`` list (see
src/designgallery/demos/blender.toml and docs/systems/blender.md). The demos use the same
file, written once into ~/.cache/designgallery/blender/.
"""
import sys

from designgallery.systems.blender import write_example

if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python examples/blender_scene.py OUT.blend")
    print(write_example(sys.argv[1]))
