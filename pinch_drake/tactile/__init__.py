"""Simulated TacTip sensing and the pose-estimation pipeline of the paper's section `dnn`."""
