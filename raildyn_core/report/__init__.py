"""What engineers read: figures (matplotlib), the HTML reports and their templates, exports (CSV,
.mat) and the reproduction of the paper's tables."""
