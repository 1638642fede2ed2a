"""VisemeLab application: Qt shell, undo commands, workers and the command-line interface."""
