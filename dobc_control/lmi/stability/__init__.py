"""lmi/stability"""
