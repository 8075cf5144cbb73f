"""Array-API backends: the gravity passes on JAX, PyTorch and any array API namespace.

The public calls (``Model.gravity_torques``, ``centroids``, ``local_gravity``,
``potential_energy``, ``center_of_mass``, ``gravity_regressor``) send NumPy arrays and
lists to the C core and any other array to :mod:`dqgravity.arrays.api`, which runs one
namespace-generic implementation of the two passes, level by level
(:mod:`dqgravity.arrays.levels`, :mod:`dqgravity.arrays.passes`).
"""
