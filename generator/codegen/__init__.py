"""The code-generation stage: plan -> C through the templates, and the generated folder with its manifest."""
