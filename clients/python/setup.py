"""Builds calor-client: generates the gRPC stubs from the repository's one
proto/ folder (the same file the Rust service is generated from), with the
grpcio-tools that pyproject.toml pins. The sdist carries a copy of the proto,
so that a wheel builds from the sdist alone."""

import pathlib
import re
import shutil

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.command.sdist import sdist

HERE = pathlib.Path(__file__).resolve().parent
REL = pathlib.Path("proto") / "calor" / "v1" / "calor.proto"
# In an sdist the copy beside setup.py; in a checkout the repository's.
CANDIDATES = [HERE / REL, HERE.parent.parent / REL]
OUT = HERE / "calor_client" / "_proto"


def proto_file():
    for p in CANDIDATES:
        if p.is_file():
            return p
    raise SystemExit(
        "calor-client: proto/calor/v1/calor.proto not found beside setup.py or in the checkout "
        f"({', '.join(map(str, CANDIDATES))})"
    )


def generate():
    PROTO = proto_file()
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


class SdistWithProto(sdist):
    """Puts the proto into the sdist, at the path `proto_file` looks first."""

    def make_release_tree(self, base_dir, files):
        super().make_release_tree(base_dir, files)
        dest = pathlib.Path(base_dir) / REL
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(proto_file(), dest)


setup(cmdclass={"build_py": BuildWithProto, "sdist": SdistWithProto})
