"""MLflow pyfunc model of an exported GLA policy (logged from this file by
:func:`pipeline.control.deploy.log_policy_model`; MLflow "models from code").

Self-contained on purpose: a serving host needs numpy, pandas and onnxruntime, not this project. The model
runs the policy's ONNX file (artifact ``onnx``): ``predict`` takes a DataFrame (or a 2-D array) whose columns
are the observation signals in physical units (accelerations [m/s^2], measured flap deflections [rad]) and
returns a DataFrame of flap commands [rad], one column per command. A policy with a command register or a
command filter (its ONNX graph has state inputs besides ``observation``) is a dynamic controller: the rows are then
consecutive samples of one run, from rest (zero states), evaluated in order.
"""

from __future__ import annotations

import mlflow
import numpy as np
import pandas as pd


class GLAPolicyModel(mlflow.pyfunc.PythonModel):
    def load_context(self, context) -> None:
        import onnxruntime

        options = onnxruntime.SessionOptions()
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        self.session = onnxruntime.InferenceSession(context.artifacts["onnx"], sess_options=options,
                                                    providers=["CPUExecutionProvider"])
        props = self.session.get_modelmeta().custom_metadata_map
        self.observation_names = props["observation_names"].split(",")
        self.command_names = props["command_names"].split(",")

    def predict(self, context, model_input: pd.DataFrame, params=None) -> pd.DataFrame:
        if isinstance(model_input, pd.DataFrame):
            missing = [n for n in self.observation_names if n not in model_input.columns]
            if missing:
                raise ValueError(f"GLA policy input: missing columns {missing}; expected {self.observation_names}")
            obs = model_input[self.observation_names].to_numpy(dtype=np.float64)
        else:
            obs = np.atleast_2d(np.asarray(model_input, dtype=np.float64))
        inputs = self.session.get_inputs()
        if len(inputs) == 1:
            (command,) = self.session.run(None, {inputs[0].name: obs})
            return pd.DataFrame(command, columns=self.command_names)
        # a dynamic controller: every further input is a state (command register, filter states), returned
        # updated as the output in the same place after the command
        states = {i.name: np.zeros((1, int(i.shape[1]))) for i in inputs[1:]}
        command = np.empty((len(obs), len(self.command_names)))
        for k in range(len(obs)):
            step, *updated = self.session.run(None, {inputs[0].name: obs[k:k + 1], **states})
            states = dict(zip(states, updated))
            command[k] = step[0]
        return pd.DataFrame(command, columns=self.command_names)


mlflow.models.set_model(GLAPolicyModel())
