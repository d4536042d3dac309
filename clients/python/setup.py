"""Builds calor-client: generates the gRPC stubs from the repository's one
proto/ folder (the same files the Rust service is generated from)."""

import pathlib
import re

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = pathlib.Path(__file__).resolve().parent
PROTO_ROOT = HERE.parent.parent / "proto"
PROTO = PROTO_ROOT / "calor" / "v1" / "calor.proto"
OUT = HERE / "calor_client" / "_proto"


def generate():
    if not PROTO.is_file():
        raise SystemExit(f"calor-client: {PROTO} not found; build from a Calor checkout")
    from grpc_tools import protoc
    import importlib.resources

    OUT.mkdir(exist_ok=True)
    include = str(importlib.resources.files("grpc_tools") / "_proto")
    rc = protoc.main([
        "protoc",
        f"-I{PROTO.parent}",
        f"-I{include}",
        f"--python_out={OUT}",
        f"--pyi_out={OUT}",
        f"--grpc_python_out={OUT}",
        str(PROTO),
    ])
    if rc != 0:
        raise SystemExit(f"calor-client: protoc failed on {PROTO} ({rc})")
    # The generated service module imports its messages as a top-level module.
    grpc_file = OUT / "calor_pb2_grpc.py"
    text = grpc_file.read_text()
    grpc_file.write_text(re.sub(r"^import calor_pb2 as", "from . import calor_pb2 as", text, flags=re.M))
    (OUT / "__init__.py").write_text('"""Stubs generated from proto/calor/v1/calor.proto."""\n')


class BuildWithProto(build_py):
    def run(self):
        generate()
        super().run()


setup(cmdclass={"build_py": BuildWithProto})
