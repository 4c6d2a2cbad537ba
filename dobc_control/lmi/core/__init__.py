"""lmi/core"""
