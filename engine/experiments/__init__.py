"""The paper's six experiments, headless: each module runs one, draws its figure and states its
findings as checks on the data it produced (see ``registry``)."""
