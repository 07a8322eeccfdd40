"""Code emission: symbolic core -> method program -> printer + template -> generated/ files.

Layered (a checked contract, ``[tool.importlinter]`` in pyproject.toml); each row imports only
from the rows below it:

``emit``            the composition root: the programs (SH methods and the lighting program) and
                    every product's file rules meet here; renders and writes the tree, atomically
                    and deterministically;
``sh_kernels``, ``lighting``, ``grid``, ``lookup``, ``shader_harness``, ``counts``
                    the products: the SH kernels' runtime and binding files; the lighting program
                    (``LIGHTING``) and its files; the C++ grid builder; the grid lookups; a compute
                    shader around one kernel (tests); the op counts of the emitted C++;
``options``         ``GenerateOptions``: what one generation emits;
``methods``, ``backends``
                    the registries: methods (ssh, scd, closed_form), each writing the steps of one
                    degree from the formulas it proves, with ``build_program``; backends (cpp,
                    glsl, hlsl, python), each a printer, type names and the band file of a method;
``ir``, ``printers``, ``files``, ``templates``
                    the pieces: steps, stores and constants (a method's degrees become one program,
                    one CSE, cut into per-degree blocks); one SymPy printer per backend; the
                    ``FileRule``; the Jinja environment.
"""
