"""Generate the gRPC code from service/grpc/proto (committed under service/grpc/gen; a test checks
it is fresh). Run: .venv/bin/python -m service.grpc.codegen"""

from __future__ import annotations

import sys
from pathlib import Path

PROTO_ROOT = Path(__file__).parent / "proto"
PROTO = "sfmgnet/v1/predictor.proto"
OUT = Path(__file__).parent / "gen"
# protoc writes imports relative to the proto root ("from sfmgnet.v1 import ..."), which would
# be this project's sfmgnet package: point them into service.grpc.gen instead.
_IMPORT = "from sfmgnet.v1 import predictor_pb2"
_FIXED = "from service.grpc.gen.sfmgnet.v1 import predictor_pb2"


def generate(out: Path = OUT) -> list[Path]:
    from grpc_tools import protoc

    target = out / "sfmgnet" / "v1"
    target.mkdir(parents=True, exist_ok=True)
    code = protoc.main(["protoc", f"-I{PROTO_ROOT}", f"--python_out={out}",
                        f"--grpc_python_out={out}", f"--pyi_out={out}", str(PROTO_ROOT / PROTO)])
    if code != 0:
        raise RuntimeError(f"protoc failed with {code}")
    files = sorted(target.glob("predictor_pb2*"))
    for path in files:
        path.write_text(path.read_text().replace(_IMPORT, _FIXED))
    for package in (out, out / "sfmgnet", target):
        (package / "__init__.py").touch()
    return files


if __name__ == "__main__":
    for written in generate(Path(sys.argv[1]) if len(sys.argv) > 1 else OUT):
        print(f"wrote {written}")
