"""Deployment formats of an exported actor: ONNX, dependency-free C99, and an MLflow (pyfunc) model.

All three compute what :class:`pipeline.control.export.SACNumpyActor` computes, from its layers alone (so any
learner whose deterministic policy is a ReLU network with a tanh output can use them):

    command [rad] = max_deflection * tanh(L_n(relu(... relu(L_1(float32(observation / scale))))))

with the observation in physical units (accelerations [m/s^2], measured flap deflections [rad]), the
normalisation in float64 and the network in float32, the precision it was trained in.

- **ONNX** (:func:`onnx_actor`, :func:`save_onnx`): input ``observation`` float64 ``(n, n_obs)``, output
  ``flap_command`` float64 ``(n, n_cmd)``; opset 17 and IR version 8, which MATLAB/Simulink
  (``importNetworkFromONNX``), TensorRT and onnxruntime read. Built node by node with ``onnx.helper``, so the
  same weights give the same bytes (no exporter, no time stamps).
- **C99** (:func:`c_sources`, :func:`save_c`): ``<name>.h`` + ``<name>.c``, weights as ``static const float``
  arrays, one function ``void <name>_step(const double observation[], double command[])``: no allocation, no
  library but ``libm`` (``tanhf``). What a Simulink S-function or a real-time target compiles.
- **MLflow pyfunc** (:func:`log_policy_model`): the ONNX file run by onnxruntime behind a signature whose
  columns are the signals (units in the model's metadata), registered as ``gla-<actuator set>``.

An actor with a command register (``command_history`` N > 0: its last N squashed actions are part of its input)
is a dynamic controller, and each form carries the register: the ONNX graph takes it as a second input
``command_register`` float64 ``(n, N n_cmd)`` (zeros at the start) and returns the next one as
``next_command_register``, for the caller to feed back (as with a recurrent network's state); the C source keeps
it in a static array, cleared by ``<name>_reset()``, so one instance per program; the pyfunc model reads the
rows of a DataFrame as consecutive samples of one run from rest. A static actor's forms have none of this.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Mapping

import numpy as np

ONNX_OPSET = 17
ONNX_IR_VERSION = 8
ONNX_INPUT, ONNX_OUTPUT = "observation", "flap_command"
ONNX_REGISTER_INPUT, ONNX_REGISTER_OUTPUT = "command_register", "next_command_register"
ONNX_FILTER_INPUT, ONNX_FILTER_OUTPUT = "filter_state", "next_filter_state"


def signal_unit(name: str) -> str:
    """Unit of an observation or command signal: accelerometers ``acc_*`` m/s^2, flaps rad."""
    return "m/s^2" if name.startswith("acc_") else "rad"


def _n_register(actor) -> int:
    """Length of the actor's command register (0: a static actor)."""
    return int(getattr(actor, "n_register", 0))


def _layers(actor) -> list[tuple[np.ndarray, np.ndarray]]:
    return [(np.asarray(W, dtype=np.float32), np.asarray(b, dtype=np.float32)) for W, b in actor.layers]


# ---- ONNX -------------------------------------------------------------------------------------------------
def onnx_actor(actor, name: str = "gla_policy"):
    """The actor as an ``onnx.ModelProto`` (see the module docstring); checked with ``onnx.checker``."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    n_obs, n_cmd = len(actor.observation_names), len(actor.command_names)
    n_reg = _n_register(actor)
    f = getattr(actor, "command_filter", None)
    inits = [numpy_helper.from_array(np.asarray(actor.observation_scale, dtype=np.float64), "observation_scale"),
             numpy_helper.from_array(np.array(actor.max_deflection, dtype=np.float64), "max_deflection")]
    nodes = [helper.make_node("Div", [ONNX_INPUT, "observation_scale"], ["normalised64"]),
             helper.make_node("Cast", ["normalised64"], ["x_obs" if n_reg else "x0"], to=TensorProto.FLOAT)]
    inputs = [helper.make_tensor_value_info(ONNX_INPUT, TensorProto.DOUBLE, ["n", n_obs])]
    outputs = [helper.make_tensor_value_info(ONNX_OUTPUT, TensorProto.DOUBLE, ["n", n_cmd])]
    if n_reg:
        # network input [observation / scale, register]; the next register is [action, register without its
        # oldest sample]
        inits += [numpy_helper.from_array(np.array([0], np.int64), "kept_start"),
                  numpy_helper.from_array(np.array([n_reg - n_cmd], np.int64), "kept_end"),
                  numpy_helper.from_array(np.array([1], np.int64), "kept_axis")]
        nodes += [helper.make_node("Cast", [ONNX_REGISTER_INPUT], ["x_reg"], to=TensorProto.FLOAT),
                  helper.make_node("Concat", ["x_obs", "x_reg"], ["x0"], axis=1)]
        inputs.append(helper.make_tensor_value_info(ONNX_REGISTER_INPUT, TensorProto.DOUBLE, ["n", n_reg]))
        outputs.append(helper.make_tensor_value_info(ONNX_REGISTER_OUTPUT, TensorProto.DOUBLE, ["n", n_reg]))
    layers = _layers(actor)
    x = "x0"
    for i, (W, b) in enumerate(layers):
        inits += [numpy_helper.from_array(W, f"W{i}"), numpy_helper.from_array(b, f"b{i}")]
        nodes += [helper.make_node("MatMul", [x, f"W{i}"], [f"m{i}"]),
                  helper.make_node("Add", [f"m{i}", f"b{i}"], [f"z{i}"])]
        x = f"z{i}"
        if i < len(layers) - 1:
            nodes.append(helper.make_node("Relu", [x], [f"h{i}"]))
            x = f"h{i}"
    nodes += [helper.make_node("Tanh", [x], ["action32"]),
              helper.make_node("Cast", ["action32"], ["action64"], to=TensorProto.DOUBLE),
              helper.make_node("Mul", ["action64", "max_deflection"], ["unfiltered" if f is not None else ONNX_OUTPUT])]
    if f is not None:
        n_f = f.n_states
        # per command channel: y = x C + D u, x' = x A^T + u B, with x (n, n_cmd, n_f), in float64
        inits += [numpy_helper.from_array(np.array([-1, n_cmd, n_f], np.int64), "channel_shape"),
                  numpy_helper.from_array(np.array([-1, n_cmd, 1], np.int64), "column_shape"),
                  numpy_helper.from_array(np.array([-1, n_cmd], np.int64), "command_shape"),
                  numpy_helper.from_array(np.array([-1, n_cmd * n_f], np.int64), "state_shape"),
                  numpy_helper.from_array(np.asarray(f.A.T, np.float64), "filter_A_T"),
                  numpy_helper.from_array(np.asarray(f.B[None, None, :], np.float64), "filter_B"),
                  numpy_helper.from_array(np.asarray(f.C[:, None], np.float64), "filter_C"),
                  numpy_helper.from_array(np.array(f.D, np.float64), "filter_D")]
        nodes += [helper.make_node("Reshape", [ONNX_FILTER_INPUT, "channel_shape"], ["fx"]),
                  helper.make_node("MatMul", ["fx", "filter_C"], ["fxc"]),
                  helper.make_node("Reshape", ["fxc", "command_shape"], ["fy_state"]),
                  helper.make_node("Mul", ["unfiltered", "filter_D"], ["fy_direct"]),
                  helper.make_node("Add", ["fy_state", "fy_direct"], [ONNX_OUTPUT]),
                  helper.make_node("MatMul", ["fx", "filter_A_T"], ["fxa"]),
                  helper.make_node("Reshape", ["unfiltered", "column_shape"], ["fu"]),
                  helper.make_node("Mul", ["fu", "filter_B"], ["fub"]),
                  helper.make_node("Add", ["fxa", "fub"], ["fx_next"]),
                  helper.make_node("Reshape", ["fx_next", "state_shape"], [ONNX_FILTER_OUTPUT])]
        inputs.append(helper.make_tensor_value_info(ONNX_FILTER_INPUT, TensorProto.DOUBLE, ["n", n_cmd * n_f]))
        outputs.append(helper.make_tensor_value_info(ONNX_FILTER_OUTPUT, TensorProto.DOUBLE, ["n", n_cmd * n_f]))
    if n_reg:
        nodes += [helper.make_node("Slice", [ONNX_REGISTER_INPUT, "kept_start", "kept_end", "kept_axis"], ["kept"]),
                  helper.make_node("Concat", ["action64", "kept"], [ONNX_REGISTER_OUTPUT], axis=1)]
    register_doc = (f"; command register of the last {actor.command_history} actions in [-1, 1] (newest first, "
                    f"zeros at the start) in {ONNX_REGISTER_INPUT}, the next one out in {ONNX_REGISTER_OUTPUT}"
                    if n_reg else "")
    if f is not None:
        register_doc += (f"; command filter ({f.description}) states in {ONNX_FILTER_INPUT} (zeros at the start), "
                         f"the next ones out in {ONNX_FILTER_OUTPUT}")
    graph = helper.make_graph(
        nodes, name, inputs=inputs, outputs=outputs, initializer=inits,
        doc_string=f"GLA policy: observation {list(actor.observation_names)} "
                   f"[{', '.join(signal_unit(n) for n in actor.observation_names)}] -> flap command "
                   f"{list(actor.command_names)} [rad], sample time {actor.dt:g} s{register_doc}")
    model = helper.make_model(graph, producer_name="gla-pipeline", producer_version="1",
                              opset_imports=[helper.make_opsetid("", ONNX_OPSET)])
    model.ir_version = ONNX_IR_VERSION
    helper.set_model_props(model, {
        "observation_names": ",".join(actor.observation_names),
        "observation_units": ",".join(signal_unit(n) for n in actor.observation_names),
        "command_names": ",".join(actor.command_names), "command_units": ",".join("rad" for _ in actor.command_names),
        "sample_time_s": repr(float(actor.dt)), "max_deflection_rad": repr(float(actor.max_deflection)),
        **({"command_history": str(actor.command_history)} if n_reg else {}),
        **({"command_filter": f.description} if f is not None else {})})
    onnx.checker.check_model(model, full_check=True)
    return model


def save_onnx(actor, path: str | Path) -> Path:
    """Write :func:`onnx_actor` to ``path`` (atomically); the same actor gives the same bytes."""
    from pipeline.io.atomic import atomic_path

    with atomic_path(path) as tmp:
        tmp.write_bytes(onnx_actor(actor).SerializeToString(deterministic=True))
    return Path(path)


# ---- C99 --------------------------------------------------------------------------------------------------
def _c_identifier(name: str) -> str:
    ident = "".join(ch if ch.isalnum() or ch == "_" else "_" for ch in name)
    if not ident or ident[0].isdigit():
        ident = "_" + ident
    return ident


def _c_float(value: float) -> str:
    """A C float literal that gives back the float32 ``value`` exactly (%.9g round-trips every float32)."""
    if not np.isfinite(value):
        raise ValueError(f"C export: weight {value} is not finite")
    text = f"{float(value):.9g}"
    return text + ("f" if any(c in text for c in ".e") else ".0f")


def _c_floats(values: np.ndarray) -> str:
    return "{" + ", ".join(_c_float(v) for v in np.asarray(values, dtype=np.float32).ravel()) + "}"


def _c_float_array(values: np.ndarray) -> str:
    """C initialiser of a 1-D (one line) or 2-D (one line per row) float32 array."""
    values = np.asarray(values, dtype=np.float32)
    if values.ndim == 1:
        return _c_floats(values)
    return "{\n    " + ",\n    ".join(_c_floats(row) for row in values) + "\n}"


def c_sources(actor, name: str = "gla_policy") -> dict[str, str]:
    """``{"<name>.h": header, "<name>.c": source}``: the actor in C99 (see the module docstring).

    The source evaluates the layers in the NumPy actor's order and precision (float32 products and sums, one
    accumulator per output in input order), so it agrees with it to float32 round-off.
    """
    name = _c_identifier(name)
    upper = name.upper()
    layers = _layers(actor)
    n_obs, n_cmd = len(actor.observation_names), len(actor.command_names)
    n_reg = _n_register(actor)
    f = getattr(actor, "command_filter", None)
    stateful = bool(n_reg) or f is not None
    widths = [W.shape[1] for W, _ in layers]
    max_width = max(widths)
    obs_doc = "\n".join(f" *   [{i}] {n} [{signal_unit(n)}]" for i, n in enumerate(actor.observation_names))
    cmd_doc = "\n".join(f" *   [{i}] {n} [rad]" for i, n in enumerate(actor.command_names))
    if stateful:
        register_define = (f"\n#define {upper}_COMMAND_HISTORY {actor.command_history}"
                           f"\n#define {upper}_N_REGISTER {n_reg}"
                           f"\n#define {upper}_FILTER_STATES {0 if f is None else f.n_states}")
        what = " and ".join(([f"its last {upper}_COMMAND_HISTORY actions (the command register) are part of its input"]
                             if n_reg else []) + ([f"its commands pass a {f.description} filter"] if f else []))
        register_decl = f"""/* One controller step: observation[{upper}_N_OBSERVATIONS] in physical units -> command[{upper}_N_COMMANDS]
 * in rad. A dynamic controller: {what};
 * the states are kept in this file's static variables -- one instance per program, not reentrant. */
void {name}_step(const double observation[{upper}_N_OBSERVATIONS], double command[{upper}_N_COMMANDS]);

/* Clear the controller's states (before a run; the program starts with them clear). */
void {name}_reset(void);
"""
    else:
        register_define = ""
        register_decl = f"""/* One controller step: observation[{upper}_N_OBSERVATIONS] in physical units -> command[{upper}_N_COMMANDS]
 * in rad. A static map: no state, no allocation, reentrant. */
void {name}_step(const double observation[{upper}_N_OBSERVATIONS], double command[{upper}_N_COMMANDS]);
"""
    header = f"""/* {name}.h -- GLA policy exported by gla-pipeline (pipeline.control.deploy). C99, no dependencies.
 *
 * command[] = max_deflection * tanh(network(observation[] / scale)), evaluated once per sample time.
 * Inputs, physical units:
{obs_doc}
 * Outputs, flap commands:
{cmd_doc}
 */
#ifndef {upper}_H
#define {upper}_H

#define {upper}_N_OBSERVATIONS {n_obs}
#define {upper}_N_COMMANDS {n_cmd}
#define {upper}_SAMPLE_TIME_S {float(actor.dt)!r}
#define {upper}_MAX_DEFLECTION_RAD {float(actor.max_deflection)!r}{register_define}

#ifdef __cplusplus
extern "C" {{
#endif

{register_decl}
#ifdef __cplusplus
}}
#endif

#endif /* {upper}_H */
"""
    parts = [f"""/* {name}.c -- GLA policy exported by gla-pipeline (pipeline.control.deploy). C99; link with -lm. */
#include "{name}.h"

#include <math.h>

static const double observation_scale[{n_obs}] = {{{", ".join(f"{float(v)!r}" for v in actor.observation_scale)}}};
"""]
    for i, (W, b) in enumerate(layers):
        parts.append(f"/* layer {i}: {W.shape[0]} -> {W.shape[1]}{', ReLU' if i < len(layers) - 1 else ', tanh'} */\n"
                     f"static const float W{i}[{W.shape[0]}][{W.shape[1]}] = {_c_float_array(W)};\n"
                     f"static const float b{i}[{W.shape[1]}] = {_c_float_array(b)};\n")
    body = []
    if n_reg:
        body += [f"/* the last {actor.command_history} actions in [-1, 1], newest first, every command per sample */",
                 f"static double command_register[{n_reg}];", ""]
    if f is not None:
        n_f = f.n_states
        body += [f"/* command filter: {f.description}; x[k+1] = A x + B u, y = C x + D u per command */",
                 f"static const double filter_A[{n_f}][{n_f}] = {{{', '.join('{' + ', '.join(repr(float(v)) for v in row) + '}' for row in f.A)}}};",
                 f"static const double filter_B[{n_f}] = {{{', '.join(repr(float(v)) for v in f.B)}}};",
                 f"static const double filter_C[{n_f}] = {{{', '.join(repr(float(v)) for v in f.C)}}};",
                 f"static const double filter_D = {float(f.D)!r};",
                 f"static double filter_state[{n_cmd}][{n_f}];", ""]
    if stateful:
        body += [f"void {name}_reset(void)", "{", "    int i, j;"]
        if n_reg:
            body += [f"    for (i = 0; i < {n_reg}; ++i) {{", "        command_register[i] = 0.0;", "    }"]
        if f is not None:
            body += [f"    for (i = 0; i < {n_cmd}; ++i) {{", f"        for (j = 0; j < {f.n_states}; ++j) {{",
                     "            filter_state[i][j] = 0.0;", "        }", "    }"]
        else:
            body += ["    (void)j;"]
        body += ["}", ""]
    body += [f"void {name}_step(const double observation[{upper}_N_OBSERVATIONS], double command[{upper}_N_COMMANDS])",
             "{",
             f"    float a[{max(max_width, n_obs + n_reg)}], z[{max_width}];",
             "    int i, j;",
             f"    for (i = 0; i < {n_obs}; ++i) {{",
             "        a[i] = (float)(observation[i] / observation_scale[i]);",
             "    }"]
    if n_reg:
        body += [f"    for (i = 0; i < {n_reg}; ++i) {{", f"        a[{n_obs} + i] = (float)command_register[i];", "    }"]
    for k, (W, _) in enumerate(layers):
        n_in, n_out = W.shape
        last = k == len(layers) - 1
        # Row by row (contiguous weights, the inner loop vectorises); each output still sums its inputs in
        # input order and adds the bias last, as the NumPy actor does.
        body += [f"    for (j = 0; j < {n_out}; ++j) {{", "        z[j] = 0.0f;", "    }",
                 f"    for (i = 0; i < {n_in}; ++i) {{",
                 "        const float ai = a[i];",
                 f"        for (j = 0; j < {n_out}; ++j) {{",
                 f"            z[j] += ai * W{k}[i][j];",
                 "        }",
                 "    }",
                 f"    for (j = 0; j < {n_out}; ++j) {{",
                 f"        z[j] += b{k}[j];" if last else f"        const float zj = z[j] + b{k}[j];",
                 *([] if last else ["        a[j] = zj > 0.0f ? zj : 0.0f;"]),
                 "    }"]
    if n_reg:
        body += [f"    for (i = {n_reg - 1}; i >= {n_cmd}; --i) {{",
                 f"        command_register[i] = command_register[i - {n_cmd}];", "    }"]
    output = ([f"        command_register[j] = (double)tanhf(z[j]);",
               f"        command[j] = command_register[j] * {upper}_MAX_DEFLECTION_RAD;"] if n_reg else
              [f"        command[j] = (double)tanhf(z[j]) * {upper}_MAX_DEFLECTION_RAD;"])
    if f is not None:
        n_f = f.n_states
        output += [f"        {{", f"            double next[{n_f}], y = filter_D * command[j];", "            int m;",
                   f"            for (i = 0; i < {n_f}; ++i) {{",
                   "                y += filter_C[i] * filter_state[j][i];",
                   "                next[i] = filter_B[i] * command[j];",
                   f"                for (m = 0; m < {n_f}; ++m) {{",
                   "                    next[i] += filter_A[i][m] * filter_state[j][m];",
                   "                }", "            }",
                   f"            for (i = 0; i < {n_f}; ++i) {{", "                filter_state[j][i] = next[i];",
                   "            }", "            command[j] = y;", "        }"]
    body += [f"    for (j = 0; j < {n_cmd}; ++j) {{", *output, "    }", "}"]
    parts.append("\n".join(body) + "\n")
    return {f"{name}.h": header, f"{name}.c": "\n".join(parts)}


def c_export_name(actuator_set: str) -> str:
    """Name of a set's C export: ``gla_<set>.h`` / ``gla_<set>.c`` with ``void gla_<set>_step(...)``."""
    return _c_identifier(f"gla_{actuator_set}")


def save_c(actor, directory: str | Path, name: str = "gla_policy") -> list[Path]:
    """Write :func:`c_sources` into ``directory``; returns the paths (header first)."""
    from pipeline.io.atomic import write_text

    written = []
    for filename, text in c_sources(actor, name).items():
        write_text(Path(directory) / filename, text)
        written.append(Path(directory) / filename)
    return written


# ---- MLflow model ----------------------------------------------------------------------------------------------
PYFUNC_REQUIREMENTS = ("numpy", "pandas", "onnxruntime")


def registered_model_name(actuator_set: str) -> str:
    return f"gla-{actuator_set}"


def policy_signature(actor):
    """MLflow signature: one float64 column per observation signal in, one per flap command [rad] out."""
    from mlflow.models import ModelSignature
    from mlflow.types import ColSpec, Schema

    return ModelSignature(inputs=Schema([ColSpec("double", n) for n in actor.observation_names]),
                          outputs=Schema([ColSpec("double", n) for n in actor.command_names]))


def log_policy_model(actor, onnx_path: str | Path, actuator_set: str, tags: Mapping[str, str] | None = None):
    """Log the ONNX actor as an MLflow pyfunc model (``policy_model`` in the active run) and register it as
    ``gla-<actuator_set>``; returns the ``ModelInfo`` (``registered_model_version`` is the new version).

    The model is :mod:`pipeline.control.pyfunc_policy` (logged from its source: it imports only numpy,
    pandas and onnxruntime) with the ONNX file as its artifact. ``predict`` takes a DataFrame with the
    observation columns in physical units and returns the flap commands [rad].
    """
    import mlflow
    import onnxruntime
    import pandas

    versions = {"numpy": np.__version__, "onnxruntime": onnxruntime.__version__, "pandas": pandas.__version__}
    metadata = {"observation_units": {n: signal_unit(n) for n in actor.observation_names},
                "command_units": {n: "rad" for n in actor.command_names},
                "sample_time_s": float(actor.dt), "max_deflection_rad": float(actor.max_deflection),
                "actuator_set": actuator_set, **{k: str(v) for k, v in (tags or {}).items()},
                **({"command_history": int(actor.command_history)} if _n_register(actor) else {})}
    with warnings.catch_warnings():   # MLflow's own input-example check trips a pandas deprecation notice
        warnings.filterwarnings("ignore", message="Operation with range is deprecated")
        info = _log_model(mlflow, actor, onnx_path, actuator_set, versions, metadata)
    return info


def _log_model(mlflow, actor, onnx_path, actuator_set: str, versions: dict, metadata: dict):
    import pandas

    return mlflow.pyfunc.log_model(
        name="policy_model", python_model=str(Path(__file__).with_name("pyfunc_policy.py")),
        artifacts={"onnx": str(onnx_path)},
        signature=policy_signature(actor), metadata=metadata,
        input_example=pandas.DataFrame(np.zeros((1, len(actor.observation_names))),
                                       columns=list(actor.observation_names)),
        pip_requirements=[f"{p}=={versions[p]}" for p in PYFUNC_REQUIREMENTS],
        registered_model_name=registered_model_name(actuator_set))
