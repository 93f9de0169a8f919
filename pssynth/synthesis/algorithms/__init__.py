"""The synthesis algorithms, one module per algorithm of the dissertation.

=====================================  =========================================
Module                                 Algorithm
=====================================  =========================================
``algorithm1_static``                  I: static decentralized output feedback
                                       (Sec. 5.2, eqs. 5.1-5.20)
``algorithm2_3_dynamic``               II + III: dynamic decentralized output
                                       feedback (Sec. 5.3, eqs. 5.26-5.49)
``algorithm4_5_structured``            IV + V: fixed-structure H2/H-inf design
                                       (Sec. 5.4, eqs. 5.53-5.78)
``algorithm6_homotopy``                VI: homotopy from the centralized to the
                                       decentralized H-inf controller (Sec. 5.5,
                                       eqs. 5.79-5.91)
``tuner``                              the multi-scenario damping tuner (the
                                       ``tune`` method; not in the dissertation)
=====================================  =========================================

Each ``algorithmN_<name>`` has a multi-model twin ``algorithmN_<name>_multi``: one
decentralized controller for several scenario plants. ``_decentral`` (the
station-by-station bookkeeping of I-III) and ``_descent`` (the shared BFGS descent) are
private helpers of these modules. Every module here imports only the building blocks of
:mod:`pssynth.synthesis` and other modules of this package; the public functions are
exported by :mod:`pssynth.synthesis`.
"""
