"""Experiments that combine the packages in one process (thesis chapter 6): the harness, the repeated move, the dynamic response, the field test."""
