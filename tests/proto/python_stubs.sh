#!/bin/sh
# The brrdf.v1 API generates Python stubs with Debian's grpc_python_plugin and they import under
# /usr/bin/python3 (python3-grpcio, python3-protobuf): the path Python scripting takes.
set -eu
proto_dir=$1
out=$2
rm -rf "$out" && mkdir -p "$out"
protoc --proto_path="$proto_dir" --python_out="$out" --grpc_out="$out" \
  --plugin=protoc-gen-grpc="$(command -v grpc_python_plugin)" "$proto_dir"/brrdf/v1/*.proto
touch "$out/brrdf/__init__.py" "$out/brrdf/v1/__init__.py"
PYTHONPATH="$out" /usr/bin/python3 - <<'PY'
from brrdf.v1 import plan_pb2, session_pb2, session_pb2_grpc, rig_pb2_grpc, data_pb2_grpc
p = plan_pb2.Plan(strategy=plan_pb2.Plan.PCA_STEERED, turntable_deg=[5, 70, 150], pairs_per_angle=5)
q = plan_pb2.Plan.FromString(p.SerializeToString())
assert list(q.turntable_deg) == [5, 70, 150] and q.pairs_per_angle == 5, q
assert hasattr(session_pb2_grpc, "SessionsStub") and hasattr(rig_pb2_grpc, "RigStub")
assert hasattr(data_pb2_grpc, "DataStub")
assert session_pb2.SessionState.Name(session_pb2.PAUSED) == "PAUSED"
print("python stubs ok")
PY
