"""SQP on the segment times alone, with every exact peak as a constraint row.

:mod:`.reduction` turns the exact checker's candidates into rows and their gradients
(local reduction), :mod:`.qp` solves the dense QP subproblem by NNLS, :mod:`.local` is
one SQP run from one start, and :mod:`.solve` the multi-start over IPOPT's starts.
"""
