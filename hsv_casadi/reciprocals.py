"""Divisions by a shared denominator as products with its reciprocal, for generated C.

A division costs the CPU about ten times a product (``divsd`` against ``mulsd``: 4-5 cycles of
throughput against one half on x86-64), and a compiler may not turn ``a / b`` into
``a * (1 / b)`` (the two round differently). The Jacobians of the vehicle's model divide by the same
few hundred quantities over and over (the chain rule of ``a / b`` gives ``-a / b^2``): the RK4
stage of the NMPC with its Jacobians divides 1,822 times by 348 denominators, and those divisions
take about 28 % of its compiled time. :func:`shared_reciprocals` rebuilds an SX Function with one
reciprocal per denominator used more than once and products in place of its divisions: the same
function to a rounding (each quotient within an ulp or two of the original's), for code that is
evaluated often and whose last bits matter to nobody (a controller's prediction model, not the
plant or the trim). The reciprocal is written 2 / (2 b), which is 1 / b exactly (doubling is exact)
while |b| <= DBL_MAX / 2; a * (1 / b) is a / b to an ulp or two while 1 / b is a normal number
(about 5.6e-309 < |b| < 2^1022) and as infinite as it where b is 0. The vehicle's denominators
are 0.01 to 1.1e12 at the trim.
"""

from __future__ import annotations

from collections import Counter

import casadi as ca


def shared_reciprocals(fn: ca.Function) -> ca.Function:
    """``fn`` (an SX Function) with each division by a denominator that divides more than once
    replaced by the product with the denominator's reciprocal, formed once; the other operations
    as they were (CasADi's own instruction list, replayed)."""
    if not fn.is_a("SXFunction"):
        raise TypeError(f"shared_reciprocals: {fn.name()} is not an SX Function")
    n = fn.n_instructions()
    ops = [fn.instruction_id(k) for k in range(n)]
    args = [fn.instruction_input(k) for k in range(n)]
    res = [fn.instruction_output(k) for k in range(n)]
    for k in range(n):  # a call of another Function (or any instruction of several results) is not replayed
        if ops[k] == ca.OP_CALL or (ops[k] != ca.OP_OUTPUT and len(res[k]) != 1):
            raise ValueError(f"shared_reciprocals: {fn.name()} calls another Function (instruction {k}); "
                             "inline it first (SX Functions called on SX symbols are)")
    # a work slot is reused: a denominator is (slot, how many times the slot was written before)
    written: Counter[int] = Counter()
    denominators: list[tuple[int, int] | None] = [None] * n
    for k in range(n):
        if ops[k] == ca.OP_DIV:
            denominators[k] = (args[k][1], written[args[k][1]])
        if ops[k] != ca.OP_OUTPUT:
            written[res[k][0]] += 1
    uses = Counter(d for d in denominators if d is not None)
    nodes = fn.instructions_sx()
    inputs = fn.sx_in()
    work: dict[int, ca.SX] = {}
    reciprocal: dict[tuple[int, int], ca.SX] = {}
    outputs: list[list[ca.SX | None]] = [[None] * fn.nnz_out(i) for i in range(fn.n_out())]
    for k in range(n):
        op, a, r = ops[k], args[k], res[k]
        if op == ca.OP_CONST:
            work[r[0]] = ca.SX(fn.instruction_constant(k))
        elif op == ca.OP_INPUT:
            work[r[0]] = inputs[a[0]].nz[a[1]]
        elif op == ca.OP_OUTPUT:
            outputs[r[0]][r[1]] = work[a[0]]
        elif op == ca.OP_DIV and uses[key := denominators[k] or (-1, 0)] > 1:
            if key not in reciprocal:  # 2 / (2 b), exactly 1 / b: CasADi writes a * (1 / b) back as a / b
                reciprocal[key] = ca.SX.binary(ca.OP_DIV, ca.SX(2.0), ca.SX.unary(ca.OP_TWICE, work[a[1]]))
            work[r[0]] = work[a[0]] * reciprocal[key]
        elif nodes[k].n_dep() == 2:
            work[r[0]] = ca.SX.binary(op, work[a[0]], work[a[1]])
        elif nodes[k].n_dep() == 1:
            work[r[0]] = ca.SX.unary(op, work[a[0]])
        else:
            raise ValueError(f"shared_reciprocals: {fn.name()}: instruction {k} (operation {op}) is not replayed")
    out = []
    for i, values in enumerate(outputs):
        nz = [ca.SX(0.0) if v is None else v for v in values]
        out.append(ca.SX(fn.sparsity_out(i), ca.vertcat(*nz)) if nz else ca.SX(fn.sparsity_out(i)))
    return ca.Function(fn.name(), inputs, out, fn.name_in(), fn.name_out())
