"""Code emission: symbolic core -> kernel spec -> printer + template -> generated/ files.

``spec``      builds a typed, straight-line kernel description (inputs, steps, outputs)
              from the SSH recurrences of ``derive.ssh`` (Q_l^m computed once, reused);
``printers``  one SymPy printer subclass per backend (literals typed for the precision);
``backends``  one small config object per backend (template folder, printer, types);
``emit``      renders the Jinja templates and writes files deterministically.
"""
