"""CasADi functions called through preallocated numpy buffers.

The MPC's functions are small; a plain Python call of a CasADi Function spends tens of
microseconds converting its arguments. ``Function.buffer()`` binds numpy arrays to the
inputs and outputs once, so a call only evaluates. Every input and output is dense.
"""

import casadi as ca
import numpy as np


class BufferedFunction:
    """A CasADi Function whose inputs and outputs live in numpy arrays.

    Write into ``self.inputs[name][:]``, call, read ``self.outputs[name]`` (matrices are
    stored column-major, CasADi's order).
    """

    def __init__(self, function: ca.Function):
        self.function = function
        self.inputs = {function.name_in(i): np.zeros(function.nnz_in(i)) for i in range(function.n_in())}
        self.outputs = {function.name_out(i): np.zeros(function.nnz_out(i)) for i in range(function.n_out())}
        for i in range(function.n_in()):
            if not function.sparsity_in(i).is_dense():
                raise ValueError(f"input {function.name_in(i)} of {function.name()} is not dense")
        for i in range(function.n_out()):
            if not function.sparsity_out(i).is_dense():
                raise ValueError(f"output {function.name_out(i)} of {function.name()} is not dense")
        self._buffer, self._evaluate = function.buffer()
        for i in range(function.n_in()):
            self._buffer.set_arg(i, memoryview(self.inputs[function.name_in(i)]))
        for i in range(function.n_out()):
            self._buffer.set_res(i, memoryview(self.outputs[function.name_out(i)]))

    def __call__(self, **inputs) -> dict[str, np.ndarray]:
        """Evaluate with the given inputs (the others keep their last values)."""
        for name, value in inputs.items():
            self.inputs[name][:] = value
        self._evaluate()
        return self.outputs
