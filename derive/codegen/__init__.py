"""Code emission: symbolic core -> method program -> printer + template -> generated/ files.

``methods``         the registry of methods (ssh, scd, closed_form): each writes the steps of
                    one degree from the formulas it proves (``derive.ssh``, ``derive.scd``, ...);
``ir``              the shared intermediate form: steps, stores, constants; a method's degrees
                    become one program (one CSE) cut into per-degree blocks;
``printers``        one SymPy printer subclass per backend (literals typed for the precision);
``backends``        the registry of backends (cpp, glsl, hlsl, python): printer, type names and
                    the files each renders;
``emit``            renders the Jinja templates and writes the tree, atomically and deterministically;
``shader_harness``  a compute shader around one shading-language kernel, for the tests.
"""
