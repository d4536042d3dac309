"""The case's mesh (mesh.py's channel.msh, in the study's MESH folder) and,
when coupled to Calor, how its user sources find Calor's C client:
CALOR_CFLAGS and CALOR_LIBS (pkg-config's --cflags and --libs of calor,
with the adapter's folder) are set by Allrun; CS_RESTART, a previous run's
checkpoint folder to continue from."""
import os


def define_domain_parameters(domain):
    if domain.param is None:
        domain.meshes = ["channel.msh"]
        if os.environ.get("CS_RESTART"):
            domain.restart_input = os.environ["CS_RESTART"]
        flags = os.environ.get("CALOR_CFLAGS")
        if flags:
            domain.compile_cflags = flags + " -DCOUPLE_CALOR"
            domain.compile_libs = os.environ["CALOR_LIBS"]
