"""``kincal.model.batch``: functions built without CSE, eliminated before compiling; cheap functions mapped serially."""

from __future__ import annotations

import numpy as np

from kincal.model.batch import COMPILED_SERIAL_INSTRUCTIONS, SERIAL_INSTRUCTIONS, THREADS, BatchFunction, common_subexpressions


def test_eliminated_subexpressions_give_the_same_numbers_with_fewer_operations(tsai):
    _, kinematics = tsai
    rng = np.random.default_rng(4)
    for function in (kinematics.sensitivity_function, kinematics.forward_step_function, kinematics.inverse_step_function):
        eliminated = common_subexpressions(function)
        assert eliminated.n_instructions() < function.n_instructions()
        for _ in range(20):
            arguments = [0.1 * rng.standard_normal(function.size_in(i)) for i in range(function.n_in())]
            for plain, fewer in zip(function.call(arguments), eliminated.call(arguments)):
                np.testing.assert_array_equal(np.array(plain), np.array(fewer))


def test_a_cheap_function_is_mapped_serially_with_the_same_numbers(tsai):
    machine, kinematics = tsai
    q = machine.home_configuration() + 0.01 * np.random.default_rng(5).standard_normal((300, kinematics.n_q))
    e = np.zeros((kinematics.n_e, 1))
    tool = BatchFunction(kinematics.tool_function)
    sensitivity = BatchFunction(kinematics.sensitivity_function)
    assert kinematics.tool_function.n_instructions() < SERIAL_INSTRUCTIONS <= kinematics.sensitivity_function.n_instructions()
    assert (tool.threads, sensitivity.threads) == (1, THREADS)
    step = BatchFunction(kinematics.forward_step_function)
    assert step.threads == THREADS
    step.compiled = True  # about 8 times cheaper per operation once compiled: one thread
    assert SERIAL_INSTRUCTIONS <= kinematics.forward_step_function.n_instructions() < COMPILED_SERIAL_INSTRUCTIONS and step.threads == 1
    threaded = BatchFunction(kinematics.tool_function)
    threaded.instructions = None  # unknown (a compiled function given): threads
    assert threaded.threads == THREADS
    for serial, parallel in zip(tool(300, q[:, :, None], e), threaded(300, q[:, :, None], e)):
        np.testing.assert_array_equal(serial, parallel)
